# /instructions (robot logs): what the robot was asked to decide, at the header's stamp.
# "pour": refill the cup now (pour, or wait while the person uses it);
# "door": a person may be heading for the door of `object_id` (open it before they arrive, or not).
std_msgs/Header header
string kind
uint32 object_id             # the object the instruction is about (the cup; the microwave or fridge); 0: none known
