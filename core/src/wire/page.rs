//! The web app's pages by path: the app routes by them and the server answers 404 for any other
//! path that is not a file, so both know the same pages.

/// A page of the web app.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Page {
    /// `/`: the start page.
    Home,
    /// `/join/{invite token}`.
    Join(String),
    /// `/instructions`: how to rate.
    Instructions,
    /// `/rate`: the rating loop.
    Rate,
    /// `/demo`: the what-if demo.
    Demo,
    /// `/admin`: the campaign dashboard.
    Admin,
    /// `/calibrate`: camera calibration.
    Calibrate,
    /// `/consent`: a crowd study's consent, before the instructions.
    Consent,
    /// `/done`: the end of a crowd study (the completion code, or why it ended).
    Done,
}

impl Page {
    /// The page at `path` (leading and trailing slashes ignored), or `None` for an unknown path.
    pub fn of(path: &str) -> Option<Page> {
        let parts: Vec<&str> = path.trim_matches('/').split('/').collect();
        Some(match parts.as_slice() {
            [""] => Page::Home,
            ["join", token] if !token.is_empty() => Page::Join((*token).to_owned()),
            ["instructions"] => Page::Instructions,
            ["rate"] => Page::Rate,
            ["demo"] => Page::Demo,
            ["admin"] => Page::Admin,
            ["calibrate"] => Page::Calibrate,
            ["consent"] => Page::Consent,
            ["done"] => Page::Done,
            _ => return None,
        })
    }

    /// The page's name in the document title.
    pub fn title(&self) -> &'static str {
        match self {
            Page::Home => "SceneRisk",
            Page::Join(_) => "Join a campaign",
            Page::Instructions => "How to rate",
            Page::Rate => "Rate clips",
            Page::Demo => "Demo",
            Page::Admin => "Campaign dashboard",
            Page::Calibrate => "Camera calibration",
            Page::Consent => "Consent",
            Page::Done => "End of the study",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Page;

    #[test]
    fn known_paths_are_pages_and_others_are_not() {
        assert_eq!(Page::of("/"), Some(Page::Home));
        assert_eq!(Page::of(""), Some(Page::Home));
        assert_eq!(Page::of("/rate/"), Some(Page::Rate));
        assert_eq!(Page::of("/join/abc"), Some(Page::Join("abc".into())));
        assert_eq!(Page::of("/done"), Some(Page::Done));
        assert_eq!(Page::of("/consent"), Some(Page::Consent));
        assert_eq!(Page::of("/join"), None);
        assert_eq!(Page::of("/join/a/b"), None);
        assert_eq!(Page::of("/nowhere"), None);
        assert_eq!(Page::of("/models/missing.srm"), None);
    }
}
