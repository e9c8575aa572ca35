from pbrtool.cli.main import run

run()
