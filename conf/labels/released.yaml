# The released ground truth (all_obj_rel.npy): one room per object, what every metric scores against
_target_: cg.train.labels.ReleasedLabels
