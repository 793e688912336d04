# /decisions (annotation): what a response policy decided at an instruction, from the past only.
std_msgs/Header header       # the instruction's stamp
string kind                  # the instruction's kind: "pour" or "door"
string policy                # e.g. "atcrf_discrete", "markov", "always_pour"
string decision              # "pour" | "wait" | "open" | "keep_closed"
uint32 object_id
uint32 observed_until_frame  # 0-based position (14 Hz) of the last frame seen
float64 window_s             # how far ahead the anticipations looked
string[] anticipations       # the top-3 anticipations it rested on, best first, as text
bool truth                   # the object was used (pour) / reached (door) within the window
bool correct
