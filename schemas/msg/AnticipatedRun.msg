# Future frames first_position..last_position (inclusive, 0-based positions at the Anticipation's
# rate_hz) over which a hypothesis' labels stay the same.
uint32 first_position
uint32 last_position
builtin_interfaces/Time first_stamp
builtin_interfaces/Time last_stamp         # extrapolated at rate_hz past the session's end
string sub_activity                        # CAD-120 vocabulary, never 'null'
string[] affordances                       # one per object, in Anticipation.object_ids order
# Room for trajectories (anticipation part 2); part 1 anticipates labels only and leaves
# moved_object at -1 and moved_object_positions empty.
int32 moved_object                         # index into object_ids of the object this run moves; -1 none
float64[] moved_object_positions           # (last_position - first_position + 1) x 3: its anticipated
                                           # centroid per frame, metres, canonical frame, row-major
