// The Makefile build's main(): what the Arduino core's main() does for this sketch, without the
// core. Kept out of the sketch folder's top level so the Arduino IDE does not compile it.
void setup();
void loop();

int main()
{
    setup();
    for (;;)
        loop();
}
