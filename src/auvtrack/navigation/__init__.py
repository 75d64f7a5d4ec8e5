"""Navigation: sensor models and the state estimator whose estimate a controller can fly on."""
