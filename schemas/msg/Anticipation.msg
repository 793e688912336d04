# /anticipation: one message per (method, segmentation, fold, anticipation point, horizon), at the
# stamp of the observed-until frame. Several methods share the topic: each message names its
# method and segmentation; messages of one stamp come in (method, segmentation, fold, horizon)
# order.
# Positions are 0-based over the session's frames at rate_hz (the frames of an annotated MCAP in
# order): the anticipation has seen positions 0..observed_until_position, its hypotheses cover
# observed_until_position + 1 .. observed_until_position + H. Stamps of future positions past
# the session's end are extrapolated at rate_hz from its last frame.
std_msgs/Header header                     # stamp: the observed-until frame's; frame_id "kinect"
builtin_interfaces/Time observed_until_stamp   # the same instant as header.stamp
uint32 observed_until_position
float64 rate_hz                            # the nominal rate positions count at
float64 horizon_s                          # how far ahead, seconds
string method                              # 'chance', 'nn_exemplar', 'co_occurrence', 'markov', 'atcrf_discrete', ...
string segmentation                        # how the observed past was segmented: 'ground_truth' | 'heuristic'
string fold                                # the model that anticipated: the fold it was fitted for
uint32[] object_ids                        # the session's objects; affordances follow this order
atcrf_msgs/AnticipationHypothesis[] hypotheses   # the best distinct hypotheses (top-3), best first
