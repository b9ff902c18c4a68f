pub mod bench;
pub mod demo;
pub mod eval;
pub mod learn;
pub mod sim;
pub mod track;
