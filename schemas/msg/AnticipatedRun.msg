# Future frames first_position..last_position (inclusive, 0-based positions at the Anticipation's
# rate_hz) over which a hypothesis' labels stay the same.
uint32 first_position
uint32 last_position
builtin_interfaces/Time first_stamp
builtin_interfaces/Time last_stamp         # extrapolated at rate_hz past the session's end
string sub_activity                        # CAD-120 vocabulary, never 'null'
string[] affordances                       # one per object, in Anticipation.object_ids order
# The hypothesis' trajectory over the run (the particle methods atcrf, full, full_no_types);
# the methods without trajectories leave moved_object at -1 and moved_object_positions empty.
int32 moved_object                         # index into object_ids of the object this run moves; -1 none,
                                           # -2 the right hand, -3 the left hand
float64[] moved_object_positions           # (last_position - first_position + 1) x 3: its anticipated
                                           # position per frame, metres, canonical frame, row-major
