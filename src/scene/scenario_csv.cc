// placeholder: in progress
