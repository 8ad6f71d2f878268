"""The model layer: scenes (object, hand, contacts, gravity, window), contact models and
scene files. Nothing here computes mechanics; everything above builds on it.

Examples
--------
>>> from dexplan.model import default_scene
>>> scene = default_scene()
>>> scene.hand.link_names, scene.contacts[1].describe()
(('palm', 'finger1', 'finger2'), 'vertex 5 on palm')
"""

from dexplan.model.contacts import CONTACT_MODELS, ContactModel, register_contact_model
from dexplan.model.contacts.vertex_on_link import VertexOnLink
from dexplan.model.hand import PALM, Finger, Hand, LinkFrames, Palm, Side
from dexplan.model.scene import (
    Gravity,
    ObjectBody,
    Scene,
    Window,
    describe_scene,
    frozen_array,
    polygon_area,
    polygon_area_centroid,
)
from dexplan.model.toml import (
    DEFAULT_SCENE_TOML,
    MAX_LENGTH,
    MAX_LENGTH_RATIO,
    MAX_LOAD,
    MIN_LENGTH,
    MIN_LOAD,
    POLYGON_TOL,
    default_scene,
    load_scene,
    scene_from_dict,
    scene_from_toml,
    scene_to_dict,
    scene_to_toml,
)

#: The contact kind of today's scenes (an object vertex on a link).
Contact = VertexOnLink

__all__ = [
    "CONTACT_MODELS",
    "DEFAULT_SCENE_TOML",
    "MAX_LENGTH",
    "MAX_LENGTH_RATIO",
    "MAX_LOAD",
    "MIN_LENGTH",
    "MIN_LOAD",
    "PALM",
    "POLYGON_TOL",
    "Contact",
    "ContactModel",
    "Finger",
    "Gravity",
    "Hand",
    "LinkFrames",
    "ObjectBody",
    "Palm",
    "Scene",
    "Side",
    "VertexOnLink",
    "Window",
    "default_scene",
    "describe_scene",
    "frozen_array",
    "load_scene",
    "polygon_area",
    "polygon_area_centroid",
    "register_contact_model",
    "scene_from_dict",
    "scene_from_toml",
    "scene_to_dict",
    "scene_to_toml",
]
