mod kannala_brandt;
mod ocam;
mod ocam_txt;
mod parser;
mod resampled;
