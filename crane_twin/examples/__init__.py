"""Examples to copy: a controller for the twin (:mod:`crane_twin.examples.controller`)."""
