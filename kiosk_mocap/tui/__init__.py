"""The terminal app: a viewer and remote control of the capture service (Textual).

The maths sits in modules that import no Textual: `cells` (pixel codes to half-block
character runs), `drawing` (silhouettes, bones, joints and floor lines on a pixel grid),
`orbit` (the played take's software 3D view), `digits` (the countdown's big digits). The
widgets in `widgets/` are thin shells over them; `link` reads the service's socket in a worker
thread; `app` puts it together with `app.tcss` beside it.
"""
