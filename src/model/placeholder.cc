// placeholder: the model work in progress replaces this file
