mod kannala_brandt;
mod ocam;
mod resampled;
mod parser;
