"""The table-top arena: a table plane, lights and cameras, from assets/arena.xml."""

from dm_control import composer

from tasks.shared import assets


class TableTop(composer.Arena):
    """The arena every JACO task is built in; its MJCF options set the physics timestep."""

    def _build(self, name='table_top'):
        super()._build(name=name, xml_path=assets.asset_path('arena.xml'))

    @property
    def table(self):
        """The table-top plane geom."""
        return self.mjcf_model.find('geom', 'table')
