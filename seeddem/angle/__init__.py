"""Reading the repose angle of a pile: the image and surface estimators, the digital angle ruler."""
