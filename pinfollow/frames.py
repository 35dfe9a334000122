"""Frame names: making them unique, as name lookups in Pinocchio require."""

from __future__ import annotations

import pinocchio as pin


def disambiguate_frames(model: pin.Model) -> list[tuple[str, str]]:
    """Rename joint frames that share their name with a link, in place.

    URDFs may name a joint like its child link (z1's ``gripperStator``, so100's
    ``gripper``). Pinocchio keeps both frames apart by their type, but ``appendModel``
    and ``getFrameId`` without a type look frames up by name alone and fail on such
    pairs. The joint frame (type JOINT or FIXED_JOINT) becomes ``<name>_joint``; the link
    frame and the joint keep their names.

    Returns:
        The ``(old, new)`` names of the renamed frames.
    """
    bodies = {str(f.name) for f in model.frames if f.type == pin.FrameType.BODY}
    taken = {str(f.name) for f in model.frames}
    renamed = []
    for fid in range(1, model.nframes):
        frame = model.frames[fid]
        if frame.type == pin.FrameType.BODY or frame.name not in bodies:
            continue
        new = f"{frame.name}_joint"
        while new in taken:
            new += "_"
        renamed.append((str(frame.name), new))
        taken.add(new)
        frame.name = new
        model.frames[fid] = frame
    return renamed
