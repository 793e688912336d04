"""Anticipation (paper sections 4, 5, 7.1; ../shared/ANTICIPATION.md): at observed frame t, a
weighted set of hypotheses of what happens over the next seconds, from frames <= t only."""
