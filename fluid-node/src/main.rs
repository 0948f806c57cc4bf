fn main() {
    eprintln!("fluid-node: the model is not implemented yet; this binary refuses to start");
    std::process::exit(2);
}
