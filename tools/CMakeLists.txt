# Operator and developer tools, one folder each; a new one is added to this list.
hivt_add_subdirectories(inspect map model_check synth train)
