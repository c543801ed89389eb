"""Visualisation: meshcat 3-D views of analysed grasps, surface plots of the metrics, browser screenshots.

- :func:`show` starts a meshcat server on 127.0.0.1 and draws one or more grasps (side by side);
  :func:`export_html` writes the same scene as one standalone HTML file; :func:`notebook` shows it inline
  in a Jupyter cell. ``camera=`` picks the view (:data:`CAMERA_PRESETS`, ``"auto"``: from the palm side).
  ``polytopes=`` adds capacity polytopes (:func:`dexmanip.capacity.capacity_polytope`; drawn by
  :mod:`dexmanip.viz.polytope`), hidden at first unless ``show_polytopes``.
- :mod:`dexmanip.viz.trajectory_view` animates a known object trajectory (hand and object along the path,
  one frame per ok waypoint) in a standalone page or the live viewer.
- :func:`plot_surfaces` draws M_v, M_f and M_w over (alpha, beta) as 3-D surfaces and heat maps.
- :func:`dexmanip.viz.browser.screenshot` renders a page in headless Chromium.

The display scale of the ellipsoids and the camera are explained in :mod:`dexmanip.viz.scene`; the layers
in :mod:`dexmanip.viz.meshcat_view`.
"""

from ..errors import VisualizationError
from .live import MeshcatView, show
from .meshcat_view import SceneInfo, StaticScene, build_scene, export_html, notebook, scene_html
from .meshes import MeshDisplay
from .plots import PlotInfo, plot_surfaces
from .scene import (
    ANGULAR_COLOR,
    CAMERA_PRESETS,
    COLORS,
    CONTACT_COLOR,
    ELLIPSOID_FRACTION,
    FORCE_COLOR,
    OBJECT_COLOR,
    REFERENCE_COLOR,
    VELOCITY_COLOR,
    AxisDisplay,
    Camera,
    EllipsoidDisplay,
    GraspLayer,
)

__all__ = [
    "ANGULAR_COLOR",
    "CAMERA_PRESETS",
    "COLORS",
    "CONTACT_COLOR",
    "ELLIPSOID_FRACTION",
    "FORCE_COLOR",
    "OBJECT_COLOR",
    "REFERENCE_COLOR",
    "VELOCITY_COLOR",
    "AxisDisplay",
    "Camera",
    "EllipsoidDisplay",
    "GraspLayer",
    "MeshDisplay",
    "MeshcatView",
    "PlotInfo",
    "SceneInfo",
    "StaticScene",
    "VisualizationError",
    "build_scene",
    "export_html",
    "notebook",
    "plot_surfaces",
    "scene_html",
    "show",
]
