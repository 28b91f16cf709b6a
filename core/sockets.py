"""The names of the lighting programs' inputs, in one table: the plan
(``core.plan``), the node groups' sockets, the OSL and GLSL parameters and
the numbers written at sync all spell them from here."""


class S:
    COLOR = "Color"
    BACK_COLOR = "Back Color"
    POSITION = "Position"
    NORMAL = "Normal"
    VIEW = "View"
    MIRROR = "Mirrored View"  # reflect(-view, normal), Phong's: r . v = mirror . l
    DIRECTION = "Direction"
    DISTANCE = "Distance"
    FACTOR = "Factor"
    LIGHT_POSITION = "Light Position"
    TO_LIGHT = "To Light"
    SPOT_DIRECTION = "Spot Direction"
    AXIS = "Axis"  # a light's unit +Z: a spot shines along -Axis
    COS_CUTOFF = "Cos Cutoff"
    EXPONENT = "Exponent"
    CONSTANT = "Constant"
    LINEAR = "Linear"
    QUADRATIC = "Quadratic"
    SHININESS = "Shininess"
    AMBIENT = "Ambient"
    DIFFUSE = "Diffuse"
    SPECULAR = "Specular"
    TEXTURE_COLOR = "Texture Color"
    TEXTURE_ALPHA = "Texture Alpha"
    GATE = "Gate"  # 1 where a gated light renders in the rendering view layer
    EYE = "Eye"  # the camera's position (a local viewer)
    VIEW_AXIS = "View Axis"  # the camera's backward axis (an infinite viewer)
    CURRENT_COLOR = "Current Color"  # glColor, clamped to [0, 1]
    CURRENT_ALPHA = "Current Alpha"  # glColor's alpha, clamped to [0, 1] (the diffuse alpha it tracks)
    VERTEX_COLOR = "Vertex Color"  # per vertex: the lit colour interpolated from the corners
    VERTEX_SPECULAR = "Vertex Specular"  # ...and its specular sum, where kept apart
    FOG_COLOR = "Fog Color"  # the fog's colour: C = f C_r + (1 - f) C_f
    FOG_END = "Fog End"
    FOG_SCALE = "Fog Scale"  # LINEAR: 1 / (end - start), 1 where they are equal
    FOG_DENSITY = "Fog Density"
    PASS = "Pass"  # 1 where the fragment passes the alpha test, 0 where it is discarded
    FRAGMENT_ALPHA = "Fragment Alpha"  # the fragment's alpha, where the blend reads it
