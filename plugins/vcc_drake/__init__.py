"""Drake backends: robot scenes, the drake checker, IRIS-NP / IRIS-ZO / IRIS-NP2."""
