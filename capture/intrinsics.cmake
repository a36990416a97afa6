# intrinsics: filled in by its owner.
