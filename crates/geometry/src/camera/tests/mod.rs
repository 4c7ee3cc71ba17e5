mod kannala_brandt;
mod ocam;
mod parser;
mod resampled;
