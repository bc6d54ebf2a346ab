"""The prism and the cube as composer entities whose MJCF lives in assets/."""

from dm_control import composer
from dm_control import mjcf

from tasks.shared import assets


class Prop(composer.Entity):
    """A rigid box prop read from an MJCF file; its single body carries a `centre` site."""

    def _build(self, filename: str, name: str):
        self._mjcf_root = mjcf.from_path(assets.asset_path(filename))
        self._mjcf_root.model = name
        body_name = filename[:-len('.xml')]  # Each file names its body and geom after itself.
        self._geom = self._mjcf_root.find('geom', body_name)
        self._body = self._mjcf_root.find('body', body_name)

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def geom(self):
        """The prop's collision geom."""
        return self._geom

    @property
    def body(self):
        """The prop's body."""
        return self._body

    @property
    def centre_site(self):
        return self._mjcf_root.find('site', 'centre')


class Prism(Prop):
    """The 8 x 3 x 3 cm prism the hand grasps (assets/prism.xml)."""

    def _build(self, name='prism'):
        super()._build('prism.xml', name)

    @property
    def bottom_site(self):
        """Centre of the prism's bottom face: the point that lands on the cube."""
        return self._mjcf_root.find('site', 'bottom')


class Cube(Prop):
    """The 5 cm cube the prism is stacked on (assets/cube.xml)."""

    def _build(self, name='cube'):
        super()._build('cube.xml', name)

    @property
    def top_site(self):
        """Centre of the cube's top face: where the prism's bottom goes."""
        return self._mjcf_root.find('site', 'top')
