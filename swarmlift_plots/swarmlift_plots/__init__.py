"""Draw the paper's figures and animations of swarmlift runs."""
