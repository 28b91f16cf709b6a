"""Socket names of the generated groups, in one table: builders, the
per-material generator and the value writer all spell them from here."""


class S:
    COLOR = "Color"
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
