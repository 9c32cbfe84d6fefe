from impedtool.cli import main

main()
