// placeholder: filled in by the map work in progress
