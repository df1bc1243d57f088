# Why one way of holding one contact candidate was dropped by one stage of the pipeline.
# The codes are grasp_nodes.core.errors.Reject's, the same numbers.
int32 TIMED_OUT=-6
int32 STAGE_UNAVAILABLE=-7
int32 NO_CONTACTS=-20
int32 NO_IK=-31
int32 OUT_OF_REACH=-32
int32 NO_HAND_IK=-33
int32 PRUNED=-34
int32 HAND_HITS_OBSTACLE=-35
int32 STILL_COLLIDING=-36
int32 TIPS_OFF=-37
int32 FINAL_COLLISION=-38
int32 JOINT_LIMITS=-39
int32 NO_DIRECTION=-41
int32 APPROACH_NO_IK=-42
int32 APPROACH_TOUCHES=-43
int32 APPROACH_COLLIDES=-44
int32 FINGER_CANNOT_OPEN=-45
int32 PATH_START=-51
int32 PATH_GOAL=-52
int32 PATH_NOT_CONNECTED=-53
int32 PATH_VERIFICATION=-54
int32 INTERNAL=-99
string stage        # contacts | wrist | approach | path
int32 candidate     # index of the candidate in the contact synthesizer's ranking (-1: the whole request)
string reason
int32 code          # one of the constants above
string realisation  # how the candidate was held: finger order, palm side, plane and palm turns, IK branch
