# One anticipated future of an Anticipation: its weight among the method's distinct hypotheses
# and its frames as runs over which the sub-activity and every object's affordance stay the same.
uint32 rank                                # its rank as in the anticipations table
float64 weight                             # normalised over all of the method's distinct hypotheses
atcrf_msgs/AnticipatedRun[] runs           # consecutive, in order, covering the whole horizon
float64[] target                           # 3 (x, y, z, metres) or none: where its motion ends within the
                                           # horizon (the heatmap's sampled target, or the centroid a hand reaches)
