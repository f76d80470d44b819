"""Studies of the seed's Sec. 5: trials, their evaluation and reports."""
