# Why one contact candidate was dropped by one stage of the pipeline.
string stage        # contacts | wrist | approach | path
int32 candidate     # index of the candidate in the contact synthesizer's ranking
string reason
