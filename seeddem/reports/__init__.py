"""Tables (Design-Expert layout), plots and the one-file HTML report."""
