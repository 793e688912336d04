# /decisions (annotated robot logs): what a response policy decided at an instruction (paper
# section 8.4), at the instruction's stamp, right after the last frame stamped at or before it;
# one message per (instruction, policy), the instruction's in the respond step's policy order.
# Positions are 0-based over the session's frames at the nominal rate (an annotated MCAP's frames).
std_msgs/Header header                     # stamp: the instruction's
string kind                                # 'pour' | 'door'
string policy                              # the anticipation method it used, or 'always_pour'
string decision                            # 'pour' | 'wait' (pour); 'open' | 'keep_closed' (door)
uint32 object_id                           # the object the instruction is about; 0: none known
int32 observed_until_position              # the last position the policy had seen; -1: none
float64 window_s                           # how far ahead the policy looked, seconds
string[] anticipations                     # the top-3 anticipations it rested on, best first
bool truth                                 # the ground truth: the object used / door reached within the window
int32 first_use_position                   # where the ground truth first has it, -1 when not
bool correct                               # the decision agrees with the ground truth
