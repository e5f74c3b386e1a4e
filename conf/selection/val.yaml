# Today's: fit on the split's train objects, choose on its val objects (for trained graph models: early
# stopping on val mAP); the chosen fit is the final one.
_target_: cg.train.selection.ValSelection
