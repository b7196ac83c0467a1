"""APRIL control: the non-contact compliance controller and its stability analysis."""
