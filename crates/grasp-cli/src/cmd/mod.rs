pub mod bank;
pub mod bench;
pub mod demo;
pub mod eval;
pub mod learn;
pub mod run;
pub mod sim;
pub mod track;
