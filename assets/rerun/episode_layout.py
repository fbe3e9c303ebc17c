"""Writes episode.rbl, a Rerun viewer layout for clearbench episode recordings.

    pip install rerun-sdk==0.36.*
    python assets/rerun/episode_layout.py        # writes assets/rerun/episode.rbl
    rerun out/view/episode-00000.rrd assets/rerun/episode.rbl

The 3D scene on the left (robot, glass, table, camera frustum, true boxes in white and
estimates coloured by category, the sensor's and stage 1's point clouds); on the right the
head camera's image (and its raw depth in a second tab), the joint angles and the task's
events.
"""

import pathlib

import rerun.blueprint as rrb

layout = rrb.Blueprint(
    rrb.Horizontal(
        rrb.Spatial3DView(
            name="Episode",
            origin="/world",
            # The depth image is already in the scene as the sensor's point cloud.
            contents=["+ /world/**", "- /world/camera/image/depth"],
            eye_controls=rrb.EyeControls3D(
                position=[1.75, -0.95, 1.35],
                look_target=[0.6, 0.0, 0.8],
                eye_up=[0.0, 0.0, 1.0],
            ),
        ),
        rrb.Vertical(
            rrb.Tabs(
                rrb.Spatial2DView(
                    name="Head camera",
                    origin="/world/camera/image",
                    contents=["+ $origin/**", "- $origin/depth"],
                ),
                rrb.Spatial2DView(
                    name="Raw depth",
                    origin="/world/camera/image",
                    contents=["+ $origin/**", "- $origin/rgb"],
                ),
            ),
            rrb.TimeSeriesView(name="Joints", origin="/joints"),
            rrb.TextLogView(name="Events", origin="/events"),
            row_shares=[3, 2, 2],
        ),
        column_shares=[3, 2],
    ),
    rrb.TimePanel(state="collapsed", play_state="following"),
    collapse_panels=True,
)
layout.save("clearbench", pathlib.Path(__file__).with_name("episode.rbl"))
