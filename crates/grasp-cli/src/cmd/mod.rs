pub mod bench;
pub mod learn;
pub mod track;
