// placeholder: filled in by the geo work in progress
