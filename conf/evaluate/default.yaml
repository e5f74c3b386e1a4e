# How ranks treat equal scores: expected | pessimistic | optimistic | index (see cg/evaluate/metrics.py).
# mAP always follows scikit-learn (tied scores share one threshold).
ties: expected
