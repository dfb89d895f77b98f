"""One module per group of commands; registered in certexplain.cli.COMMANDS."""
