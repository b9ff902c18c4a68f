pub mod bench;
pub mod learn;
