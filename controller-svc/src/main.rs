fn main() {
    eprintln!("controller-svc: serving over Zenoh is not available yet");
    std::process::exit(2);
}
