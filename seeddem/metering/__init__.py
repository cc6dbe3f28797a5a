"""The fluted-wheel metering studies of paper 2."""
