from cobra_cli.cli import main

main()
