from keyposes.cli import main

# the guard matters: worker processes of `keyposes batch --jobs N` are spawned and import
# the main module again, which must not run the command a second time
if __name__ == "__main__":
    raise SystemExit(main())
