from dyngrasp.objects.registry import (
    OBJECTS,
    OBSTACLE_NAMES,
    ObjectSpec,
    Primitive,
    builtin_object_names,
    get_object,
    object_names,
)

__all__ = [
    "OBJECTS",
    "OBSTACLE_NAMES",
    "ObjectSpec",
    "Primitive",
    "builtin_object_names",
    "get_object",
    "object_names",
]
