# Why one way of holding one contact candidate was dropped by one stage of the pipeline.
string stage        # contacts | wrist | approach | path
int32 candidate     # index of the candidate in the contact synthesizer's ranking (-1: the whole request)
string reason
int32 code          # a grasp_msgs/ResultCode constant (-20..-54, -6, -7 or -99)
string realisation  # how the candidate was held: finger order, palm side, plane and palm turns, IK branch
