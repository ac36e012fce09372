"""Datasets: the InterHuman layout reader, windows and masks, augmentations, the CMU builder."""
