//! burn networks of egomocap: FisheyeViT, the pixel-aligned 3D heatmap head, training and
//! evaluation (issue #4; under construction).
