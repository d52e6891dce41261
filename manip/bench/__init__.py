"""`manip bench`: the speed of the training loops, the Gymnasium environments, the estimator
protocol, the output-error rung and the renderer against the physics floor, measured side by side
(`speed`). May import manip.study and everything below it."""
