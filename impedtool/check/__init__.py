"""`impedtool check`: rules over spec files, suppression comments, output formats."""
