// placeholder: filled in by the preprocessing work in progress
