from pbrtool.cli.main import main

main()
