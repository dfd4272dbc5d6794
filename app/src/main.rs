//! Entry point of the web app; natively a no-op so the workspace builds everywhere.

fn main() {
    #[cfg(target_arch = "wasm32")]
    scenerisk_app::start();
}
