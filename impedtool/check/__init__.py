"""`impedtool check`: the CI gate's engine (:mod:`.engine`), one module per rule (:mod:`.rules`,
each module's docstring its documentation), suppression comments (:mod:`.suppress`) and output
formats (:mod:`.formats`)."""
